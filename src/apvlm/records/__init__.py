"""What a run leaves behind: typed episode and results records, written and read in one place."""
