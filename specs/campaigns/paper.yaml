# The paper's evaluation (Table I): hypotheses H1 and H2 on test scenarios TS 1-3.
# Run: rvmon campaign specs/campaigns/paper.yaml   (rvmon demo runs it too)
campaign: The paper's evaluation of the function monitor (Table I)
spec: ../model_car.rv
scenarios:
  TS 1:
    input: ../scenarios/ts1_pedestrian_outside_roi.jsonl
    description: pedestrian dummy ahead, outside the ROI, seen by lidar only
  TS 2:
    input: ../scenarios/ts2_pedestrian_inside_roi.jsonl
    description: pedestrian dummy ahead, inside the ROI, seen by lidar only
  TS 3:
    input: ../scenarios/ts3_traffic_light_inside_roi.jsonl
    description: traffic light inside the ROI, seen by camera and lidar
hypotheses:
  # After the start-up (the first lists arrive at 4 ms and 12 ms), the monitor says ...
  H1:
    claim: consistent throughout after 100 ms
    requirement: SR-1
    expect: {TS 1: true, TS 2: false, TS 3: true}
  H2:
    claim: inconsistent throughout after 100 ms
    requirement: SR-1
    expect: {TS 1: false, TS 2: true, TS 3: false}
