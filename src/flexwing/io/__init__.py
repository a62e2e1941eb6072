"""flexwing.io"""
