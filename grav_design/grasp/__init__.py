"""grav_design.grasp"""
