"""strategies/mcts"""
