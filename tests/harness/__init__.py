# RESTIR test harness: Cycles/engine rendering to numpy and noise-aware image statistics.
