"""strategies/rss"""
