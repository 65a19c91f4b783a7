"""grav_design.batch"""
