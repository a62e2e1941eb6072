"""flexwing.plot"""
