"""The nodes' shared helpers that need no ROS graph: a request asked again until answered."""

from rclpy.task import Future

from stickslip_ros.ros.common import Asked


class LosesAnswers:
    """A parameter service whose first ``lost`` answers never come (Fast DDS dropped them)."""

    def __init__(self, lost: int):
        self.lost, self.requests = lost, []

    def send(self) -> Future:
        future = Future()
        self.requests.append(future)
        if len(self.requests) > self.lost:
            future.set_result(f'answer to request {len(self.requests)}')
        return future


def test_a_lost_answer_is_asked_again_until_one_comes():
    service = LosesAnswers(lost=2)
    asked = Asked(service.send, retry=0.0, attempts=5)
    while not asked.done():
        pass
    assert asked.answer() == 'answer to request 3' and len(service.requests) == 3


def test_a_late_answer_to_an_earlier_request_is_taken():
    service = LosesAnswers(lost=10)
    asked = Asked(service.send, retry=0.0, attempts=5)
    assert not asked.done() and len(service.requests) == 2
    service.requests[0].set_result('late answer to request 1')
    assert asked.done() and asked.answer() == 'late answer to request 1'
    assert len(service.requests) == 2


def test_a_service_that_never_answers_is_given_up_after_the_attempts():
    service = LosesAnswers(lost=10)
    asked = Asked(service.send, retry=0.0, attempts=3)
    while not asked.done():
        pass
    assert asked.answer() is None and len(service.requests) == 3
    assert asked.waited() == '3 requests over 0 s'


def test_no_second_request_before_the_retry_time():
    service = LosesAnswers(lost=10)
    asked = Asked(service.send, retry=60.0)
    assert not asked.done() and not asked.done() and len(service.requests) == 1
