"""The Cye world: MuJoCo model, Gymnasium envs, and the primitive controllers."""
