"""sim: validate Cartesian reproductions on a Franka Panda in headless MuJoCo."""
