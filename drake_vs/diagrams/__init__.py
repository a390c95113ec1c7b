"""Layer 4, diagrams: the station (plant, scene graph, robot, workcell, target, camera, joint
control), the free-flying and eye-in-hand builders, simulation and its stop rule, latency
analysis of a built diagram.  Imports core, perception and systems; never the application."""
