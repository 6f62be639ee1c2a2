"""pseudolabels."""
