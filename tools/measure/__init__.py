"""Measurements of the host and of real-time runs beside ``bench/``: hop-by-hop latency reports,
the stall probe, the memory watch, the hardware-in-the-loop harness and the fault matrix."""
