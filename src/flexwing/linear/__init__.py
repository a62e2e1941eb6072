"""flexwing.linear"""
