"""grav_design.analysis"""
