# A REPRESENTATIVE fin-stabilised 9-inch sounding-rocket stage in its coast phase,
# in the spirit of the seed paper's Fig. 3 (Nitehawk 9-in. second stage). It is not
# the data of any real vehicle: every number below is an engineering estimate whose
# origin is stated, chosen to be self-consistent and of the right order.
name: sounding-rocket-9in (representative)
notes: >-
  Representative values, not flight data. SI units, slopes per radian, rate
  derivatives per (q l / V), Magnus per (p l / V).
reference_area: 0.04104      # m^2: pi/4 * (9 in = 0.2286 m)^2
reference_length: 0.2286     # m: the 9 in diameter, the usual normalising length
mass: 200.0                  # kg: burnt-out 9-in stage about 4 m long (~50 kg/m)
axial_inertia: 1.3           # kg m^2: m r^2 / 2 with r = 0.114 m (thin-walled ~ solid estimate)
transverse_inertia: 267.0    # kg m^2: m L^2 / 12 with L = 4 m (uniform slender body)
aero:
  # Normal-force slope: body + four fins by Barrowman-style estimates, falling
  # supersonically as fin lift drops roughly as 1/sqrt(Mach^2 - 1).
  CN_alpha: {mach: [0.8, 1.2, 2.0, 3.0, 4.0, 5.0], value: [11.0, 12.5, 11.0, 10.0, 9.3, 8.8]}
  # Zero-lift drag: typical slender finned rocket curve, transonic peak, supersonic decay.
  CD: {mach: [0.8, 1.1, 1.5, 2.0, 3.0, 4.0, 5.0], value: [0.40, 0.62, 0.55, 0.48, 0.40, 0.35, 0.32]}
  # Static moment slope about the burnout CG: -CN_alpha times a static margin of about
  # 2 calibres.
  CM_alpha: {mach: [0.8, 1.2, 2.0, 3.0, 4.0, 5.0], value: [-22.0, -25.0, -22.0, -20.0, -18.6, -17.6]}
  # Pitch damping: fins' normal force times their lever arm squared,
  # -2 CN_fins (x_fins / l)^2 with x_fins ~ 8 calibres aft of the CG; constant estimate.
  CMq_plus_CMalphadot: -500.0
  # Magnus moment: small for a finned body; zero in this representative case.
  CMp_alpha: 0.0
