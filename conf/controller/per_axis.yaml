# The docking's learning lateral controller (docs/docking.md): one learner per lateral axis.
kind: per_axis        # per_axis: learner 2i+a is axis a (y, z) of simulation i; mimo (controller=mimo): one learner for both axes
input: 2              # 2: (e_rtrans/0.3, de_rtrans/dt/0.03) (thesis 7.2); 4: with e_p2p and its rate (eq. 7.1)
value_range: 1.4      # the value grid spans +-value_range bounds (trials end at 1; >1 keeps the PD start exact at the edges)
