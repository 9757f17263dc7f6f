# PainAnim pain preset: Shakes it off: the pain is gone in a second or two and the walk picks up at once.
import bpy

p = bpy.context.active_object.painanim

p.pain_strength = 1.0
p.pain_decay = 1.5
p.theta_lower = 0.4
p.theta_upper = 0.2
p.use_stationary_time = False
p.stationary_seconds = 4.0
p.min_loop_seconds = 0.5
p.min_lower_return_seconds = 0.5
p.blend_seconds = 0.2
p.blend_curve = 'ease_in_out'
p.return_seconds = 0.6
p.walk_restart_seconds = 0.6
p.final_walk_seconds = 2.0
p.hand_delay_seconds = 0.1
p.hand_seconds = 0.3
p.hand_curve = 'sine'
