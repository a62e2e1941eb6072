"""flexwing.analysis: stability and divergence analyses over the same model."""
