"""Where the shipped data is found: the source tree, the install prefix, the ament index."""
import shutil
from pathlib import Path

import pytest

from umis_control.model import description
from umis_control.model.description import default_description_path, load_description

REPO = Path(__file__).resolve().parents[1]


def test_the_source_tree_is_found_first():
    assert default_description_path() == REPO / 'config' / 'umis.yaml'


def _fake_code(root: Path) -> str:
    """Where description.py would be in an installed tree under ``root``."""
    return str(root / 'lib' / 'python3.11' / 'site-packages' / 'umis_control' / 'model'
               / 'description.py')


def test_the_install_prefix_of_the_code(tmp_path, monkeypatch):
    prefix = tmp_path / 'install' / 'umis'
    (prefix / 'share' / 'umis' / 'config').mkdir(parents=True)
    shutil.copy(REPO / 'config' / 'umis.yaml', prefix / 'share' / 'umis' / 'config')
    monkeypatch.setattr(description, '__file__', _fake_code(prefix))
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    path = default_description_path()
    assert path == prefix / 'share' / 'umis' / 'config' / 'umis.yaml'
    assert load_description().source == str(path)


def test_the_ament_index(tmp_path, monkeypatch):
    pytest.importorskip('ament_index_python')
    prefix = tmp_path / 'elsewhere'                      # a prefix unrelated to the code's
    (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages').mkdir(parents=True)
    (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'umis').write_text('')
    (prefix / 'share' / 'umis' / 'config').mkdir(parents=True)
    shutil.copy(REPO / 'config' / 'umis.yaml', prefix / 'share' / 'umis' / 'config')
    monkeypatch.setattr(description, '__file__', _fake_code(tmp_path / 'code_without_data'))
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(prefix))
    assert default_description_path() == prefix / 'share' / 'umis' / 'config' / 'umis.yaml'


def test_nothing_found_names_the_source_tree_path(tmp_path, monkeypatch):
    monkeypatch.setattr(description, '__file__', _fake_code(tmp_path / 'bare'))
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    monkeypatch.setattr(description.sys, 'prefix', str(tmp_path / 'no_prefix'))
    with pytest.raises(description.DescriptionError) as info:
        load_description()
    message = str(info.value)
    assert 'not installed' in message and str(tmp_path / 'no_prefix' / 'share' / 'umis') in message
