"""flexwing.aero"""
