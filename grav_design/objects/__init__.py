"""grav_design.objects"""
