"""Reports: plan summaries, comparisons, plots, checks, 3-D scenes (animation, viewer), atomic output."""
