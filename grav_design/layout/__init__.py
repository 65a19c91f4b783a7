"""grav_design.layout"""
