"""insactor.planners"""
