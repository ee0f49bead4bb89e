"""strategies/rwa"""
