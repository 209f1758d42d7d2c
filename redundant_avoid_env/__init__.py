"""redundant-avoid: obstacle avoidance for a redundant planar arm as a Gymnasium environment."""
