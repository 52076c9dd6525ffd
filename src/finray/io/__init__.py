"""Run outputs: atomic files, time series, summaries, plots."""
