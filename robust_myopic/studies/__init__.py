"""Studies: scenarios with the paper's parameters, random instances, validation, benchmarks,
campaigns and the Theorem 1 check. They read run records and call the controller and the
simulator; nothing on the controller side imports them."""
