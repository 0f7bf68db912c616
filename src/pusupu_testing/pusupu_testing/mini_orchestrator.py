"""Test helper: the orchestrator's skeleton on top of Supervisor.

    python -m pusupu_testing.mini_orchestrator PARAMS_FILE REPORT_JSON
Starts recorder + talker, configures and activates them, prints "running" and the
children's pids (``running {"recorder": PID, "talker": PID}``), waits; on SIGINT/SIGTERM
stops every child (recorder last) and writes the exit codes.
"""
import json
import sys
import time
from pathlib import Path

from pusupu_bringup.supervisor import ChildSpec, Supervisor
from pusupu_common.stop_signals import StopRequested, raise_on_signals
from pusupu_ros.node_base import params_file_args


def main() -> int:
    params, report = sys.argv[1], sys.argv[2]
    raise_on_signals()
    sup = Supervisor([
        ChildSpec.module("recorder", "pusupu_bag_transport.recorder_node", *params_file_args(params)),
        ChildSpec.module("talker", "pusupu_testing.talker", *params_file_args(params)),
    ])
    reason = "finished"
    try:
        sup.start()
        sup.wait_for_nodes(timeout_s=60)
        sup.transition_all("configure")
        sup.transition_all("activate")
        print("running", json.dumps({n: c.proc.pid for n, c in sup.children.items()}), flush=True)
        while True:
            died = sup.poll()
            if died:
                reason = f"died: {died}"
                break
            time.sleep(0.05)
    except StopRequested as exc:
        reason = str(exc)
    finally:
        codes = sup.stop()
        sup.close()
        Path(report).write_text(json.dumps({"reason": reason, "exit_codes": codes, "domain": sup.domain_id}))
    return 0 if reason.startswith("stopped") else 1


if __name__ == "__main__":
    sys.exit(main())
