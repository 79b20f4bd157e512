"""One AP-VLM episode: action spaces, Knowledge, the loop, the step and episode types, and their metrics."""
