//! facegear-planner: sweep files to plans (stub).
