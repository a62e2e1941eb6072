"""flexwing.coupling"""
