"""explorekit: frontier-based robot exploration with learned termination and saliency (a research framework)."""

__version__ = "0.1.0"
