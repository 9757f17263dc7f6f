# PainAnim pain preset: The defaults: a clear hurt that fades over about ten seconds.
import bpy

p = bpy.context.active_object.painanim

p.pain_strength = 1.0
p.pain_decay = 8.0
p.theta_lower = 0.4
p.theta_upper = 0.2
p.use_stationary_time = False
p.stationary_seconds = 4.0
p.min_loop_seconds = 1.0
p.min_lower_return_seconds = 1.0
p.blend_seconds = 0.3
p.blend_curve = 'ease_in_out'
p.return_seconds = 1.0
p.walk_restart_seconds = 1.5
p.final_walk_seconds = 2.0
p.hand_delay_seconds = 0.15
p.hand_seconds = 0.5
p.hand_curve = 'ease_in_out'
