"""Camera geometry, units and the Table I measures: the bottom layer under every service."""
