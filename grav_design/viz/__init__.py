"""grav_design.viz"""
