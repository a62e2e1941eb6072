"""flexwing.cases"""
