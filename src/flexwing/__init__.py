"""flexwing: aeroelasticity and flight dynamics of very flexible aircraft."""

__version__ = "0.1.0"
