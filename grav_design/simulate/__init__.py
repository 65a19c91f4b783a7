"""grav_design.simulate"""
