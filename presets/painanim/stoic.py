# PainAnim pain preset: takes the hit with little show: mild pain that fades slowly, a slow, controlled hand.
import bpy

p = bpy.context.active_object.painanim

p.pain_strength = 0.6
p.pain_decay = 5.0
p.theta_lower = 0.4
p.theta_upper = 0.2
p.use_stationary_time = False
p.stationary_seconds = 4.0
p.min_loop_seconds = 1.0
p.min_lower_return_seconds = 0.5
p.blend_seconds = 0.5
p.blend_curve = 'ease_in_out'
p.return_seconds = 1.5
p.walk_restart_seconds = 1.0
p.final_walk_seconds = 2.0
p.hand_delay_seconds = 0.4
p.hand_seconds = 0.8
p.hand_curve = 'ease_in_out'
