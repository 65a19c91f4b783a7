"""grav_design.hand"""
