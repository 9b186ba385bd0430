# One learner for both lateral axes (thesis 8.2's MIMO proposal; torch_ctrl/systems/docking/mimo.py).
kind: mimo            # mimo: learner i flies both lateral axes of simulation i, actions (u_y, u_z)
input: 2              # per-axis block: 2 gives the 4-D state (e_y, de_y, e_z, de_z) (normalised); 4 the 8-D form with e_p2p and its rate per axis
value_range: 1.4      # the value grid spans +-value_range bounds (trials end at 1; >1 keeps the PD start exact at the edges)
