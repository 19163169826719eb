"""Builders of the TOSM site A-boxes (the paper's site, SKKU, generated sites) and the counts of the
paper's Tables 4 and 5. `python -m services.knowledge.sitegen paper|skku` rewrites the data files."""
