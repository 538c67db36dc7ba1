"""What the robosuite tasks share: the simulator wrapper, the OSC_POSE rollout model, the obstacle and the view."""
