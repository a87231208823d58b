"""manip_design: design and analysis of a planar parallelogram arm (pallet loader)."""
