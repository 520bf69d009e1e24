"""Model predictive planner: target estimates in, the first window's (distance, heading) command out."""
