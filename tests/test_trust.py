"""The check of a topic's publishers against the graph's (umis_msgs_py.trust), in process."""
from umis_msgs_py import names as N
from umis_msgs_py.trust import UNNAMED, PublisherCheck, expected_publishers, node_name


def test_the_graph_names_one_publisher_per_checked_topic():
    assert expected_publishers(N.EFFORT_COMMAND, 6) == ('/umis/controller',)
    assert expected_publishers(N.REFERENCE, 6) == ('/umis/trajectory',)
    assert expected_publishers(N.PLANT_FRAME, 6) == ('/umis/plant',)
    assert expected_publishers(N.BOARDS_DRIVE, 6) == expected_publishers(N.BOARDS_STATE, 6) == ('/umis/joint_boards',)
    for axis in (1, 6):
        for topic in (N.board_state_topic(axis), N.board_drive_topic(axis), N.board_status_topic(axis)):
            assert expected_publishers(topic, 6) == (f'/umis/joint_board_{axis}',)
    assert expected_publishers(N.board_state_topic(7), 6) == ()
    assert expected_publishers(N.DIAGNOSTICS, 6) == ()
    assert node_name('_NODE_NAMESPACE_UNKNOWN_', '_NODE_NAME_UNKNOWN_') == UNNAMED == '(unnamed node)'
    assert node_name('/umis/', 'controller') == node_name('/umis', 'controller') == '/umis/controller'


def test_a_stranger_or_a_second_publisher_is_refused_and_named_the_list_asked_only_on_a_change():
    asked = []
    pubs = ['/umis/controller']

    def listing():
        asked.append(1)
        return list(pubs)
    check = PublisherCheck(N.EFFORT_COMMAND, ['/umis/controller'], 'effort commands')
    assert check.update(0, listing) is None and not asked          # not discovered yet
    assert check.update(1, listing) is None and not check.refused and len(asked) == 1
    for _ in range(100):                                           # per message: the count only
        assert check.update(1, listing) is None
    assert len(asked) == 1
    pubs.append('/rogue/node')
    note = check.update(2, listing)
    assert note == check.refused and len(asked) == 2
    assert '/umis/effort_command: 2 publishers (/umis/controller, /rogue/node)' in note
    assert '/rogue/node not a publisher the graph names' in note and 'only /umis/controller' in note
    assert check.update(2, listing) is None and check.detections == 1
    pubs.remove('/rogue/node')
    note = check.update(1, listing)
    assert not check.refused and 'only /umis/controller publishes again' in note
    pubs[:] = ['/umis/impostor']                                   # replaced between two messages
    assert check.update(1, listing) is None                        # the count alone cannot tell
    assert '/umis/impostor not a publisher' in check.update(1, listing, force=True)
    pubs[:] = ['/umis/controller', '/umis/controller']             # the same name twice
    assert 'more than one publisher' in check.update(2, listing)


def test_one_publisher_not_yet_named_waits_for_its_name_more_matched_than_listed_are_strangers():
    check = PublisherCheck(N.EFFORT_COMMAND, ['/umis/controller'])
    assert check.update(1, lambda: []) is None and check.count == -1 and not check.refused
    assert check.update(1, lambda: ['(unnamed node)']) is None and check.count == -1
    assert check.update(1, lambda: ['/umis/controller']) is None and check.count == 1
    note = check.update(2, lambda: ['/umis/controller'])          # the graph behind the match
    assert note and '(unnamed node) not a publisher the graph names' in note
