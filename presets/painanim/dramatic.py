# PainAnim pain preset: A big show: strong pain, a long hurt loop, a fast grab at the wound.
import bpy

p = bpy.context.active_object.painanim

p.pain_strength = 2.5
p.pain_decay = 6.0
p.theta_lower = 0.4
p.theta_upper = 0.2
p.use_stationary_time = False
p.stationary_seconds = 4.0
p.min_loop_seconds = 2.0
p.min_lower_return_seconds = 2.0
p.blend_seconds = 0.2
p.blend_curve = 'ease_in_out'
p.return_seconds = 1.2
p.walk_restart_seconds = 2.5
p.final_walk_seconds = 2.0
p.hand_delay_seconds = 0.05
p.hand_seconds = 0.35
p.hand_curve = 'ease_in_out'
