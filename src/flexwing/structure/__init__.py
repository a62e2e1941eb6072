"""flexwing.structure"""
