"""Host-side analysis for case metrics: analytic references, per-bubble time series."""
