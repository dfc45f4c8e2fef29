"""Studies: many runs (settings × seeds) from one typed file, run in parallel and resumably, the
transfer experiment on their best genotypes, and the report with tables and figures."""
