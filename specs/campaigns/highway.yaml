# The passenger car on simulated roads (highway-env, tools/make_highway.py) at 20-30 m/s with
# time alignment on: 2.5D camera boxes against the lidar projected into the same camera, with the
# injected faults of specs/scenarios/<scenario>.faults.json.
# Run: rvmon campaign specs/campaigns/highway.yaml
campaign: A passenger car on a highway and at a merge, nominal stretches and injected faults
spec: ../passenger_car.rv
scenarios:
  HW 1:
    input: ../scenarios/highway.jsonl
    description: highway at 25 m/s; camera misses the vehicle ahead at 6.0 s, lidar calls it a truck at 11.0 s, camera silent at 15.0 s
  HW 2:
    input: ../scenarios/merge.jsonl
    description: merge from an on-ramp, 30 to 22 m/s; camera misses the vehicle ahead at 2.5 s, lidar calls it a truck at 5.0 s, camera silent at 7.5 s
hypotheses:
  H1:
    claim: consistent throughout after 200 ms before 2.5 s
    requirement: SR-1
    expect: {HW 1: true, HW 2: true}
  H2:
    claim: inconsistent at least once after 2.5 s before 2.6 s
    requirement: SR-1
    expect: {HW 1: false, HW 2: true}
  H3:
    claim: consistent throughout after 3.3 s before 5 s
    requirement: SR-1
    expect: {HW 1: true, HW 2: true}
  H4:
    claim: inconsistent at least once after 5 s before 5.1 s
    requirement: SR-1
    expect: {HW 1: false, HW 2: true}
  H5:
    claim: consistent throughout after 5.6 s before 7.5 s
    requirement: SR-1
    expect: {HW 1: false, HW 2: true}
  H6:
    claim: no_data at least once after 7.5 s before 7.7 s
    requirement: SR-1
    expect: {HW 1: false, HW 2: true}
  H7:
    claim: consistent throughout after 8.3 s before 10 s
    requirement: SR-1
    expect: {HW 1: true, HW 2: true}
  H8:
    claim: inconsistent at least once after 6 s before 6.1 s
    requirement: SR-1
    expect: {HW 1: true, HW 2: false}
  H9:
    claim: consistent throughout after 6.6 s before 11 s
    requirement: SR-1
    expect: {HW 1: true, HW 2: false}
  H10:
    claim: inconsistent at least once after 11 s before 11.1 s
    requirement: SR-1
    expect: {HW 1: true, HW 2: false}
  H11:
    claim: no_data at least once after 15 s before 15.2 s
    requirement: SR-1
    expect: {HW 1: true, HW 2: false}
  H12:
    claim: consistent throughout after 15.7 s
    requirement: SR-1
    expect: {HW 1: true, HW 2: false}
