site_name: omni3_gym
site_description: Gymnasium environments for a three-wheeled omnidirectional robot with rigid-body dynamics and a calibrated Robotino
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
plugins:
  - search
  - gen-files:
      scripts:
        - docs/gen_pages.py
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
exclude_docs: |
  gen_pages.py
nav:
  - Quickstart: index.md
  - Environments: environments.md
  - Tasks:
      - Go to pose: tasks/go_to_pose.md
      - Path following: tasks/path_following.md
      - Go to pose, goal-conditioned: tasks/go_to_pose_goal.md
      - Navigation: tasks/navigation.md
      - Navigation, goal-conditioned: tasks/navigation_goal.md
  - Guides:
      - From the ideal model to a real drive: drives.md
      - Training for the real robot: real_robot.md
      - "Training for the real robot: the tables": real_robot_training.md
      - The real Robotino, its data and calibration: real_robot_report.md
      - Fast and reference models: real_robot/fidelity.md
      - Calibrating from your own logs: real_robot/your_own_logs.md
      - Training, evaluation, recording, sweeps: training.md
      - Run folders, resuming and loading safely: run_folders.md
      - The benchmark and robustness: benchmark_guide.md
      - "The benchmark: the report": benchmark.md
      - Robustness: robustness.md
      - Export and running a policy on a robot: export.md
      - The physics core: physics.md
      - "The physics: the model": model.md
      - The model report: model_report.md
      - Performance: performance.md
      - Development: development.md
  - API reference:
      - Environments: reference/environments.md
      - Tasks: reference/tasks.md
      - Parameters and randomisation: reference/parameters.md
      - Physics: reference/physics.md
      - Drives and sensing: reference/drives_and_sensing.md
      - Reference models: reference/reference_models.md
      - Baselines: reference/baselines.md
      - The real Robotino: reference/real_robot.md
      - Training and experiments: reference/experiment.md
      - On the robot: reference/deploy.md
      - Compilation: reference/compilation.md
