"""Episode logs: the MCAP writer (`mcap_log`), the salvage reader and readers over run folders."""
