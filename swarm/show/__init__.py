"""Pictures of a mission: the paper's figures, the timeline, the monitor's figures and the HTML
view.
"""
