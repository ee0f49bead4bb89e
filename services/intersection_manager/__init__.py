"""The intersection manager: a lockstep participant that serves a strategy's infrastructure (AIM)."""
