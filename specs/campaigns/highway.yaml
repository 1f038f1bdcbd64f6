# The passenger car on a simulated highway (highway-env, tools/make_highway.py), at about 25 m/s with
# time alignment on, with the injected faults of specs/scenarios/highway.faults.json.
# Run: rvmon campaign specs/campaigns/highway.yaml
campaign: A passenger car on a highway, nominal stretches and injected faults
spec: ../passenger_car.rv
scenarios:
  HW 1:
    input: ../scenarios/highway.jsonl
    description: highway at 25 m/s; camera misses the vehicle ahead at 6.0 s, lidar calls it a truck at 11.0 s, camera silent at 15.0 s
hypotheses:
  H1:
    claim: consistent throughout after 200 ms before 6 s
    requirement: SR-1
    expect: {HW 1: true}
  H2:
    claim: inconsistent at least once after 6 s before 6.1 s
    requirement: SR-1
    expect: {HW 1: true}
  H3:
    claim: consistent throughout after 6.6 s before 11 s
    requirement: SR-1
    expect: {HW 1: true}
  H4:
    claim: inconsistent at least once after 11 s before 11.1 s
    requirement: SR-1
    expect: {HW 1: true}
  H5:
    claim: no_data at least once after 15 s before 15.2 s
    requirement: SR-1
    expect: {HW 1: true}
  H6:
    claim: consistent throughout after 15.7 s
    requirement: SR-1
    expect: {HW 1: true}
