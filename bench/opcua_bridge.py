"""The OPC UA and WITS0 bridges under a client each (prints, never asserts).

    .venv/bin/python bench/opcua_bridge.py [--seconds 60]

The node at real-time factor 1 with the drawworks and the pumps, recording; drill_sim_opcua beside it; an asyncua
client in this process subscribed to every measurement at a 100 ms publishing interval (queues of 10) with OPC UA's
StatusValueTimestamp trigger, a notification for every value written, one equal to the last one too. Prints, per
variable, the values the client was notified of and how many of the node's read-outs (or served samples) between
its first and last it missed, found by matching the notified values to the node's bag; drill_sim_wits beside it
with witskit's TCP reader and decoder taking every frame; each bridge's CPU; and the node's achieved factor
(/diagnostics) with both bridges and, in a second run, without them.
"""
from __future__ import annotations

import argparse
import asyncio
import json
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from node_timing import cpu_seconds, start_node  # noqa: E402

from asyncua import Client, ua  # noqa: E402

from drill_sim.bags.simulation_bag import read_samples  # noqa: E402
from drill_sim.live.manifest import DICTIONARIES, MEASUREMENTS  # noqa: E402
from drill_sim.live.opcua_bridge import TRUTH_EVERY  # noqa: E402

RIG = ("hoist.model:=drawworks", "pumps.model:=hydraulics", "surface.flow_rate:=2000.0", "hoist.controller:=wob")
PORT = 48091
WITS_PORT = 5091


def read_wits(frames: list, errors: list, stop) -> None:
    """witskit's reader and decoder, every frame until ``stop`` is set."""
    from loguru import logger
    from witskit.decoder.wits_decoder import WITSDecoder
    from witskit.transport.tcp_reader import TCPReader

    decoder = WITSDecoder(use_metric_units=True)
    logger.remove()  # witskit logs every line it decodes at DEBUG
    reader = TCPReader("127.0.0.1", WITS_PORT)
    for raw in reader.stream():
        decoded = decoder.decode_frame(raw)
        frames.append(time.monotonic())
        errors.extend(decoded.errors)
        if stop.is_set():
            break
    reader.close()


class Notified:
    def __init__(self) -> None:
        self.values: dict[str, list[float]] = {}
        self.topics: dict[int, str] = {}

    def datachange_notification(self, node, value, data) -> None:
        self.values.setdefault(self.topics[data.monitored_item.ClientHandle], []).append(value)

    def request(self, topic: str, node) -> ua.MonitoredItemCreateRequest:
        handle = len(self.topics) + 1
        self.topics[handle] = topic
        every_write = ua.DataChangeFilter(Trigger=ua.DataChangeTrigger.StatusValueTimestamp)
        parameters = ua.MonitoringParameters(ClientHandle=handle, SamplingInterval=0.0, QueueSize=10,
                                             DiscardOldest=True, Filter=every_write)
        item = ua.ReadValueId(NodeId=node.nodeid, AttributeId=ua.AttributeIds.Value)
        return ua.MonitoredItemCreateRequest(ItemToMonitor=item, MonitoringMode=ua.MonitoringMode.Reporting,
                                             RequestedParameters=parameters)


def missed(got: list[float], made: np.ndarray, every: int) -> tuple[int, int]:
    """(values made between the first and last notified, how many of them were not notified): the notified
    values matched in order to the node's, at each phase of the bridge's one-in-``every``."""
    best = (0, len(got))
    for phase in range(every):
        served = made[phase::every]
        for start in np.flatnonzero(served == got[0]):
            matched, cursor = 0, start
            for value in got:
                found = np.flatnonzero(served[cursor:] == value)
                if not len(found):
                    break
                cursor += int(found[0]) + 1
                matched += 1
            if matched == len(got):
                span = cursor - start
                if best[0] == 0 or span - matched < best[1]:
                    best = (span, span - matched)
    return best


async def watch(seconds: float) -> tuple[Notified, float, float]:
    client = Client(f"opc.tcp://127.0.0.1:{PORT}/", timeout=10)
    for _ in range(100):
        try:
            await client.connect()
            break
        except (OSError, asyncio.TimeoutError):
            await asyncio.sleep(0.2)
    index = await client.get_namespace_index(DICTIONARIES)
    hub = await client.nodes.objects.get_child([f"{index}:DDHubServer"])
    notified = Notified()
    requests = []
    for signal in MEASUREMENTS:
        query = ("PREFIX ddhub: <http://ddhub.no/>\nSELECT ?s WHERE { ?dp a ddhub:" + signal.dwis_class +
                 " ; ddhub:HasDynamicValue ?s . }")
        answer = json.loads(await hub.call_method(f"{index}:ResolveQuery", ua.Variant([query],
                                                                                       ua.VariantType.String)))
        [row] = [result["Items"][0] for result in answer["Results"]]
        node = client.get_node(ua.NodeId(row["ID"], await client.get_namespace_index(row["NameSpace"])))
        requests.append(notified.request(signal.topic.name, node))
    await asyncio.sleep(3.0)
    subscription = await client.create_subscription(100, notified)
    await subscription.create_monitored_items(requests)
    started = time.time()
    await asyncio.sleep(seconds)
    await subscription.delete()
    stopped = time.time()
    await client.disconnect()
    return notified, started, stopped


def achieved(bag: Path) -> float:
    """The median of the achieved real-time factor the node's /diagnostics gave (kept in its bag)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    from drill_sim.bags.reader import BagReader

    factors = []
    with BagReader(bag) as reader:
        for info, _, data in reader.messages():
            if info.topic.endswith("/diagnostics"):
                status = deserialize_message(data, DiagnosticArray).status[0]
                factors += [float(v.value) for v in status.values if v.key == "achieved_real_time_factor"]
    return float(sorted(factors)[len(factors) // 2]) if factors else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    args = parser.parse_args()
    executable = Path(sys.executable).parent
    with tempfile.TemporaryDirectory() as directory:
        for with_bridge in (True, False):
            bag = Path(directory) / ("bridged" if with_bridge else "alone")
            node = start_node(1.0, record=str(bag), overrides=RIG)
            bridge = wits = None
            try:
                time.sleep(5.0)
                wall = time.time()
                if with_bridge:
                    bridge = subprocess.Popen([str(executable / "drill_sim_opcua"), "--port", str(PORT)],
                                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                    wits = subprocess.Popen([str(executable / "drill_sim_wits"), "--port", str(WITS_PORT)],
                                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                    cpu, wits_cpu = cpu_seconds(bridge.pid), cpu_seconds(wits.pid)
                    frames, errors, done = [], [], threading.Event()
                    time.sleep(3.0)
                    reading = threading.Thread(target=read_wits, args=(frames, errors, done))
                    reading.start()
                    notified, started, stopped = asyncio.run(watch(args.seconds))
                    done.set()
                    reading.join(timeout=10)
                    bridge_cpu = (cpu_seconds(bridge.pid) - cpu) / (stopped - wall)
                    wits_cpu = (cpu_seconds(wits.pid) - wits_cpu) / (stopped - wall)
                else:
                    time.sleep(args.seconds + 3.0)
            finally:
                for process in (bridge, wits):
                    if process is not None:
                        process.terminate()
                        process.wait(timeout=30)
                node.terminate()
                node.wait(timeout=30)
            recorded = read_samples(bag)
            span = recorded.rows["time"][-1] - recorded.rows["time"][0]
            label = "with both bridges and a client each" if with_bridge else "without the bridges"
            print(f"node at factor 1 {label}: achieved factor {achieved(bag):.3f} (median of its /diagnostics), "
                  f"{span:.1f} simulated s in the bag")
            if with_bridge:
                print(f"OPC UA bridge CPU: {bridge_cpu:.1%} of one core while the client watched for "
                      f"{args.seconds:g} s; WITS0 bridge CPU: {wits_cpu:.1%}")
                gaps = np.diff(frames)
                print(f"WITS0: {len(frames)} frames read by witskit, {len(errors)} decoding errors, median gap "
                      f"{np.median(gaps):.3f} s, longest {gaps.max():.3f} s")
                fields = {"bit/depth": "depth", "bit/rate_of_penetration": "rate_of_penetration",
                          "hole/depth": "hole_depth", "surface/flow_rate": "flow_rate"}
                for signal in MEASUREMENTS:
                    topic = signal.topic.name
                    got = notified.values.get(topic, [])
                    if topic in recorded.measured:
                        made, every, kind = recorded.measured[topic][1] * signal.to_si, 1, "read-outs"
                    else:  # the model's value: the bridge serves one sample in TRUTH_EVERY
                        made, every, kind = recorded.rows[fields[topic]], TRUTH_EVERY, "served samples"
                    span, misses = missed(got, made, every) if got else (0, 0)
                    print(f"  {signal.id:14s} {len(got):5d} values notified in {args.seconds:g} s: {misses} missed of "
                          f"the {span} {kind} between the first and the last")

if __name__ == "__main__":
    main()
