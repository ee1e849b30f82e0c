# A fleet in ROS 2's YAML launch format, for machines with ROS 2 Jazzy installed:
#
#   ros2 launch launch_scripts/fleet.launch.yaml uavs:=4 episodes:=3 seed:=7 namespace:=/fleet_a
#   ros2 launch launch_scripts/fleet.launch.yaml record:=true bag:=/tmp/fleet_bag
#
# The world node, one actor node per UAV (up to 6, the paper's largest fleet: Jazzy's launch has no loop,
# so each actor is there once with a condition on `uavs`) and, with record:=true, the recorder. The nodes
# are this workspace's binaries (`bin`, by default target/release next to this folder; build them with
# `cargo build --release`), not ROS packages, so each is an `executable` with its ROS arguments written
# out. Every node reads the shared params file; `-p` settings override it. The world's exit ends the
# launch. tests/tests/launch_file.rs checks that every executable, parameter and file named here exists,
# and flies the fleet this file describes.
launch:
  - arg: {name: uavs, default: "3", description: "fleet size, 1 to 6"}
  - arg: {name: episodes, default: "3", description: "episodes the world runs, then it exits"}
  - arg: {name: seed, default: "1", description: "the run seed of the world's episodes"}
  - arg: {name: horizon, default: "200", description: "slots per episode"}
  - arg: {name: policy, default: "heuristic", description: "heuristic, or a checkpoint file for every actor"}
  - arg: {name: namespace, default: "", description: "fleet namespace such as /fleet_a; empty is the root"}
  - arg: {name: params_file, default: "$(dirname)/config/fleet.yaml", description: "shared ROS params file"}
  - arg: {name: metrics, default: "/tmp/aeris-fleet-metrics.jsonl", description: "the world's JSON lines"}
  - arg: {name: record, default: "false", description: "also record the fleet's topics into `bag`"}
  - arg: {name: bag, default: "/tmp/aeris-fleet-bag", description: "the bag folder (must not exist)"}
  - arg: {name: bin, default: "$(dirname)/../target/release", description: "folder of the node binaries"}

  - executable:
      name: world
      cmd: >-
        $(var bin)/world --ros-args -r __ns:=$(var namespace)/ --params-file $(var params_file)
        -p world.num_uavs:=$(var uavs) -p world.horizon:=$(var horizon) -p episodes:=$(var episodes)
        -p seed:=$(var seed) -p metrics_out:=$(var metrics) -p wait_for_recorder:=$(var record)
      output: screen
      on_exit: shutdown

  - executable:
      name: recorder
      if: $(var record)
      cmd: $(var bin)/recorder --out $(var bag) --uavs $(var uavs) --ros-args -r __ns:=$(var namespace)/
      output: screen

  - executable:
      name: actor0
      if: $(eval '$(var uavs) > 0')
      cmd: >-
        $(var bin)/actor --ros-args -r __ns:=$(var namespace)/uav0 --params-file $(var params_file)
        -p world.num_uavs:=$(var uavs) -p world.horizon:=$(var horizon) -p policy:=$(var policy)
        -p wait_for_recorder:=$(var record)
  - executable:
      name: actor1
      if: $(eval '$(var uavs) > 1')
      cmd: >-
        $(var bin)/actor --ros-args -r __ns:=$(var namespace)/uav1 --params-file $(var params_file)
        -p world.num_uavs:=$(var uavs) -p world.horizon:=$(var horizon) -p policy:=$(var policy)
        -p wait_for_recorder:=$(var record)
  - executable:
      name: actor2
      if: $(eval '$(var uavs) > 2')
      cmd: >-
        $(var bin)/actor --ros-args -r __ns:=$(var namespace)/uav2 --params-file $(var params_file)
        -p world.num_uavs:=$(var uavs) -p world.horizon:=$(var horizon) -p policy:=$(var policy)
        -p wait_for_recorder:=$(var record)
  - executable:
      name: actor3
      if: $(eval '$(var uavs) > 3')
      cmd: >-
        $(var bin)/actor --ros-args -r __ns:=$(var namespace)/uav3 --params-file $(var params_file)
        -p world.num_uavs:=$(var uavs) -p world.horizon:=$(var horizon) -p policy:=$(var policy)
        -p wait_for_recorder:=$(var record)
  - executable:
      name: actor4
      if: $(eval '$(var uavs) > 4')
      cmd: >-
        $(var bin)/actor --ros-args -r __ns:=$(var namespace)/uav4 --params-file $(var params_file)
        -p world.num_uavs:=$(var uavs) -p world.horizon:=$(var horizon) -p policy:=$(var policy)
        -p wait_for_recorder:=$(var record)
  - executable:
      name: actor5
      if: $(eval '$(var uavs) > 5')
      cmd: >-
        $(var bin)/actor --ros-args -r __ns:=$(var namespace)/uav5 --params-file $(var params_file)
        -p world.num_uavs:=$(var uavs) -p world.horizon:=$(var horizon) -p policy:=$(var policy)
        -p wait_for_recorder:=$(var record)
