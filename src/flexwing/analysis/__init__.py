"""flexwing.analysis"""
